"""The physics layer: the body (a solid cylinder per bone, Plagenhoef masses), whole-body momenta about the COM and
the forces and torques they imply (`body`), motion quality (`quality`: foot skate, jumps at transitions) and
footskate cleanup (`footskate`).

May import: mgcore.base, mgcore.motion.
"""
