"""The MDP of the paper (Eq. 2 state, Eq. 3 reward), the episode memory, the gymnasium env and its vector face.

One MDP over two worlds: everything here reads what a world reports and never asks which world it is.
"""
