"""Taichi kernels of the event-based simulator (one module per concern).

motion.py   analytic motion between events (sliding, rolling, spinning)
roots.py    first entering root of the contact quadratics and quartics
events.py   next-event times: transitions, ball-ball, cushions, jaws, pockets
resolve.py  collision models: cue strike, ball-ball, ball-cushion
simulate.py the per-shot event-loop kernel (one thread per shot)
"""
