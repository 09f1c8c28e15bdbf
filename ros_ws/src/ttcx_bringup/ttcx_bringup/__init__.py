"""TTC-X bringup: the script launcher (``ttcx_bringup.launcher``) and the graphs it starts
(installed in ``share/ttcx_bringup/graphs``)."""
