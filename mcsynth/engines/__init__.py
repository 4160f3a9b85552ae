"""Game solvers: enumerated and symbolic GR(1) games, bounded games, encoders.

An engine here builds a game of a spec and solves it; what every engine
needs after solving (extraction, verification, cores, counterstrategies)
and the registry of engines by name live one layer up, in
:mod:`mcsynth.synthesis`.
"""
