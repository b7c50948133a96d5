# For the tests' graphs (tests/conftest.py start_sim_graph): the bite-choice page on a free
# port on loopback, so two graphs never fight over 8080.
web_ui:
  ros__parameters:
    port: 0
    bind: 127.0.0.1
