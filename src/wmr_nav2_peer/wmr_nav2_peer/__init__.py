"""The Nav2 peer: Nav2's Rotation Shim around Regulated Pure Pursuit as a controller kind (nav2_peer)."""
