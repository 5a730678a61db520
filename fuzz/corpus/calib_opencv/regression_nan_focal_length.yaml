%YAML:1.0
---
image_width: 640
image_height: 480
K: [ .nan, 0., 320., 0., 190., 240., 0., 0., 1. ]
D: [ 0., 0., 0., 0. ]
