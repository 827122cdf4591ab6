"""The movement primitives (paper Sec. II-A, II-B): the desired trajectory ``q_d`` of every joint, and its start.

- :mod:`fel.primitive.rhythmic`: the rhythmic DMP (Eq. 1) with exact sensitivities, one cycle at a time;
- :mod:`fel.primitive.imitation`: weights by least squares (Eq. 2), the period by Fourier analysis;
- :mod:`fel.primitive.demonstration`: the demonstrations imitated (a generated sine or a CSV file).
"""
