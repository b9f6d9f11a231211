import os

# Headless: pygame draws off-screen, matplotlib writes files.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")
