"""The synthesis layer: engines as users call them, above the game solvers.

``cli -> flow/bench -> synthesis -> engines -> logic``: :mod:`mcsynth.engines`
builds and solves games; this package does what every engine needs after
solving -- strategy extraction (:mod:`.extract`), the environment's
counterstrategy (:mod:`.counter`), the unrealizable core (:mod:`.core`), the
call to ``verify`` -- and holds the registry of engines by name
(:mod:`.registry`).
"""
