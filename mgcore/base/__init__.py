"""The base layer: small pieces every layer may use — input validation with one-line errors (`validate`), atomic
files and folders (`atomic`), and the package's bundled resources (`resources`).

May import: nothing of mg.
"""
