"""The FMU source folders (one per FMU, Modelica Reference-FMUs layout), installed as the package data
`testbench.plant.fmus`; `testbench.plant.build` compiles them into the per-user cache."""
