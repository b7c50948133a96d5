# Parameters for running beside an ADA-style robot (README: "Beside an ADA-style system").
# Give it to every node: run_graph.py -- --params-file config/ada.yaml; each node reads only
# its own section. The wrist camera crosses between ADA's computers compressed.
camera:
  ros__parameters:
    color_transport: compressed
    depth_transport: compressedDepth
