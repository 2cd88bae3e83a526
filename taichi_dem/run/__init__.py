"""Running a scene: the runner's stages, frames, checkpoints and resume (``scene_runner``),
and what is written each frame (``recorder``; a drum's flow numbers: ``drum_recorder``).
"""
