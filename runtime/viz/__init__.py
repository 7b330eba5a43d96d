"""Pictures of a run: the figures, the video and the browser replay."""
