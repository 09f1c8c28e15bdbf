# Real PTZ cameras for the ONVIF adapter (onvif_adapter's cameras_file). Camera ids are those
# of the network (/ttcx/network); each orientation index maps to one preset of the camera, by
# preset token or, when no token matches, by preset name (the adapter logs the camera's presets
# when one is missing). Passwords never go in this file: password_env names an environment
# variable, password_file a file whose first line is the password (chmod 600).
defaults:
  username: ttcx                # ONVIF user (operator or user level: GotoPreset, GetStatus)
  password_env: TTCX_ONVIF_PASSWORD
  profile: Profile_1            # media profile token with the PTZ configuration
  move_timeout_s: 20.0          # a move not reported IDLE by then is an error [s]
  request_timeout_s: 2.0        # one SOAP request [s]
  min_dwell_s: 10.0             # shortest time between moves (the network's, if longer) [s]
cameras:
  "1":
    address: 10.20.0.11         # host[:port] or http(s)://host[:port] of the device service
    presets: ["1", "2", "3", "4"]       # orientations 0..3 of camera 1
  "2":
    address: http://10.20.0.12:8080
    password_file: /etc/ttcx/camera2.secret
    presets: {0: north, 1: east, 2: south}  # by preset name
