"""Policies: the paper's MLP and its file format, running normalisation, gait policies, escapees
and their registry, scripted chasers, and the actor that binds a policy to a role.
"""
