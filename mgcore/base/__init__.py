"""The base layer: small pieces every layer may use — input validation with one-line errors (`validate`), atomic
files and folders (`atomic`), the package's bundled resources (`resources`) and warning lines summarised per
kind (`messages`).

May import: nothing of mg.
"""
