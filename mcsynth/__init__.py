"""mcsynth: compositional GR(1) synthesis of verified multi-robot control software.

The flow follows Spellini, Lora, Fummi and Chattopadhyay, "Compositional
Design of Multi-Robot Systems Control Software on ROS" (CODES+ISSS 2019):
requirements become assume-guarantee contracts, robot contracts are
synthesized into verified Mealy machines, the composition is validated by
simulation, and ROS nodes are generated.  The core is pure: it never prints
and never exits; ``mcsynth.cli`` is the only place that does.
"""

__all__ = ["__version__"]

__version__ = "0.1.0"
