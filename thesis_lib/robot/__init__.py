"""ARNE (section 4.5.1), simulated and real: the robot, its exploration and its link.

- :mod:`~thesis_lib.robot.arne`: the simulated robot (kinematics, encoders, bumper, sonar)
- :mod:`~thesis_lib.robot.explore`: Lee and Recce's simple wall following (9.4.3, 9.5.3)
- :mod:`~thesis_lib.robot.runs`: simulated runs as traces (``thesis simulate run``)
- :mod:`~thesis_lib.robot.units`, :mod:`~thesis_lib.robot.link`: the ARNE link protocol
  and the host's client (``docs/arne-link.md``)
- :mod:`~thesis_lib.robot.virtual`: the virtual robot behind the link (``virtual-arne``)
- :mod:`~thesis_lib.robot.capture`: recording a run over the link (``thesis capture``)
"""
