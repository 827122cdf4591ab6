"""What ``fel check`` (and every run, before it simulates) verifies of a fixed-base config against its robot.

- :mod:`fel.check.roles`: every movable joint has a role, every joint is actuated;
- :mod:`fel.check.validation`: gains, targets and the sampled loop, before anything is simulated;
- :mod:`fel.check.sampled_loop`: the sampled closed loop of the PD roles that these checks decide on;
- :mod:`fel.check.periodic`: the sampled closed loop linearized over the whole initial cycle;
- :mod:`fel.check.gains`: PD gains from the sampled-loop model (``--suggest-gains``);
- :mod:`fel.check.report`: everything the check finds, and the table it prints.
"""
