"""TTC-X ONVIF adapter: real PTZ cameras behind the set-tilt service (core, client, node)."""
