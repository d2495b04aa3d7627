# Co-GAIL's original 2D-Fetch-Quest demonstrations (one <id>.txt per demo; in Co-GAIL's repository the
# folder is dataset/dataset-continuous-info-act). Convert with
#   cogail dataset convert-original SRC_DIR --root DIR
name: cogail_original_fetch
repo_id: cogail/original_fetch
source: original
fps: 10
# Folder of the <id>.txt files; SRC_DIR on the command line takes its place.
src: null
# Co-GAIL's own split, inclusive demo-id ranges: 120 train demos, 60 for replay evaluation.
splits:
  train: [[0, 39], [100, 139], [150, 189]]
  heldout: [[60, 99], [140, 149], [190, 199]]
# Strategy label per demo-id range. Default: the paper's 3-label merge (the first 100 demos, two
# strategies, share one label). The role label is read off the data (who reaches a diamond first).
strategy_groups:
  - {ids: [0, 99], label: 0}
  - {ids: [100, 149], label: 1}
  - {ids: [150, 199], label: 2}
