# Your own sets: params=user params.file=/path/to/sets.yaml, a YAML with a 'sets' list in the
# library's shape (conf/param_sets.yaml: mappings with a name and the 8 fields, or 8-element
# lists), validated. The evaluation env adds them to its sets (conf/stage/evaluate.yaml).
file: ???        # the YAML file (relative to the launch directory)
select: null     # null: every set of the file, in its order; or a list of its set names
