"""mg core: pure numpy motion-graph library (no GL imports).

Data flow: bvh → kinematics → dataset → body → distance → graph → walk (see docs/architecture.md).
"""

__version__ = "0.1.0"
