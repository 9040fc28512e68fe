"""Prediction models of the car's velocity dynamics at the loop step: learned TS (ANFIS) and physics (LTV)."""
