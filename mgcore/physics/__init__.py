"""The physics layer: the body (a solid cylinder per bone, Plagenhoef masses), whole-body momenta about the COM and
the forces and torques they imply (`body`), motion quality (`quality`: foot skate, jumps at transitions),
footskate cleanup (`footskate`) and the plausibility of a clip's dynamics (`plausibility`).

May import: mgcore.base, mgcore.motion.
"""
