"""The study layer: experiments over many graphs — the sweep (`sweep`), exact foot skate of the walks it replays
(`replay_quality`), statistics (`stats`), verdicts (`verdicts`), charts (`charts`) and the write-up
(`writeup`, entry point `report`).

May import: every layer below (base, motion, physics, database, synthesis).
"""
