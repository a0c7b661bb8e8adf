# Your own sets: params=user params.file=/path/to/sets.yaml (a YAML with a 'sets' list).
file: ???
sets: null
