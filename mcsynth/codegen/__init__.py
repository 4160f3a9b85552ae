"""ROS 1 code generation (step 8 of the flow; Spellini et al., CODES+ISSS 2019, Sec. 6-7).

:mod:`.ros` writes the catkin packages, :mod:`.design` is their input,
:mod:`.table` / :mod:`.mealy_cpp` / :mod:`.mealy_py` turn a Mealy machine
into a compact transition table, :mod:`.names` keeps scenario names out of
the code, :mod:`.rosrun` builds and runs generated workspaces.
"""

__all__: list[str] = []
