# Your own courses: python eval.py checkpoint=<ckpt> suite=scenes suite.path=<scene file | folder | suite YAML>
# Scene files are grouped into levels (table columns) by their `level` field; a suite YAML brings its levels.
name: scenes
kind: closed_loop
runs: 5
path: ???
