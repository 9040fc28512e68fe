extends: pi_closed_loop.yaml
name: pi_controller_fmu
description: >
  The PI closed-loop case of pi_closed_loop.yaml with the controller brought as an FMU: PI_Controller, the same
  law in C behind the FMI 2.0 front end (fmus/pi_controller), stepped by the master at the loop step. Same group
  as the Python PI block: the comparison table shows them side by side (their traces agree to round-off).
tags: [closed-loop, pi, controller-fmu]
controller: {type: fmu, fmu: PI_Controller}
