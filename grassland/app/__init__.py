"""The application: algorithm registry, CLI, campaigns, run store, reports and figures.

The only layer that imports the solver folders (``formulations``, ``heuristics``, ``baselines``).

Its one piece of wiring: outside algorithms are imported, to check them, in a child that the
runner supervises (:func:`grassland.app.runner.probe`). The runner sits above the registry that
loads them (it runs the registry's algorithms), so its probe is handed down here, once, as the
package loads (:func:`grassland.app.plugins.use_probe`).
"""

from grassland.app import plugins, runner

plugins.use_probe(runner.probe)
