# feeding-web-ui: the bite-choice page for the person being fed (nodes/web_ui).
# Open http://<robot>:8080/?token=<token> on the phone. With no token here the node makes a
# random one at every start and logs the URL with it; set one to keep a bookmark working.
web_ui:
  ros__parameters:
    port: 8080
    # 0.0.0.0: the phone on the robot's network can reach it; 127.0.0.1: this machine only.
    bind: 0.0.0.0
    token: ""
    image_rate_hz: 5.0
    jpeg_quality: 80
    goal_timeout_s: 300.0
