"""The simulator layer: LIBERO's scene on robosuite and MuJoCo, and its renderers.

* :mod:`~mugil_envs.sim.scene`: one LIBERO task's compiled scene (reset, step, state).
* :mod:`~mugil_envs.sim.render`: raw-MuJoCo offscreen rendering of the requested cameras.
* :mod:`~mugil_envs.sim.fast_render`: the render-only twin with decimated meshes.
* :mod:`~mugil_envs.sim.meshes`: mesh decimation and its on-disk cache.
* :mod:`~mugil_envs.sim.gl`: headless OpenGL backend selection and its errors.
"""
