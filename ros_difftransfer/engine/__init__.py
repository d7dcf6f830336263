"""The C MuJoCo engine: scenes, the Franka Kitchen scene and its judge, IK, demonstrations, replays (no JAX)."""
