"""The learned TS model and its identification settings, installed as the package data `testbench.model.shipped`."""
