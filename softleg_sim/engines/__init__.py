"""Simulation engines of the soft robots.

``native`` is the leg's joint-space plant (:mod:`.native`); ``mujoco`` runs the leg and the
quadruped on MuJoCo (:mod:`.mujoco`).
"""
