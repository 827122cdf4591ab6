"""A run: the experiment built from a config, its seeds run over worker processes, and its run folder written.

Named ``runs`` (not ``run``) because ``fel.run`` is the public function: a subpackage of that name would be bound as
the attribute ``fel.run`` once imported, and shadow the function.

- :mod:`fel.runs.build`: the one place that knows every kind of experiment (arm or walker);
- :mod:`fel.runs.runner`: the seeds in batches over worker processes, with progress, merged;
- :mod:`fel.runs.results`: the run folder's files (resolved config, ``summary.json``, ``rollouts.npz``), atomically;
- :mod:`fel.runs.plots`: the figures like the paper's;
- :mod:`fel.runs.output`: a run folder from a result (files, figures, viewer page).
"""
