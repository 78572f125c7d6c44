"""Paper B: Mirsalim & Mansuri, adaptive control of a PM DC motor with a gravity load.

Modules, by the paper's sections:

* ``params``: the MicroMo 3540 datasheet (Appendix) in SI units, chosen values, the
  coefficients of Eqs. (3) and (12), and the datasheet's self-consistency checks.
* ``plants``: the third-order model (Eq. 3) and the design model (Eqs. 12-13) as plants in volts,
  a load-torque disturbance and a rig with angle noise.
* ``timescales``: Sec. 2, third- against second-order response and the parasitic voltage
  (Eqs. 6-8).
* ``discrete``: Sec. 3, the four discrete models (Eqs. 18, 22, 23, 24) against the exact ZOH.
* ``rls``: Sec. 4, the regression model (Eqs. 25-28) and recursive least squares (Eq. 29).
* ``selftuning``: Secs. 5-6, feedback linearisation (Eq. 33) with minimum-variance (Eqs. 38-40)
  and pole-placement self-tuners, and the pulse reference.
* ``metrics``: settling time, overshoot, RMS error and saturation of a pulse-tracking run.
"""
