# Any body model file (suittrack-body/1: a body.json of a dataset, or a model acquired by suittrack-acquire).
#   body=file body.path=<body.json>
type: file
path: ???
