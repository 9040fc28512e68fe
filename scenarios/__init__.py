"""The example scenario suite, installed as the package data `testbench.examples` (`testbench init`, `testbench bench`)."""
