"""A stand-in for the bridge's Python that never answers its handshake."""
import time

time.sleep(600)
