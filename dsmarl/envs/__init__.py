"""Environments. Only the flocking navigation task of the paper so far (`dsmarl.envs.flocking`)."""
