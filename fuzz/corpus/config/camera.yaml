%YAML:1.0
Camera.type: "PinHole"
Camera.fx: 517.306408
Camera.fy: 516.469215
Camera.cx: 318.643040
Camera.cy: 255.313989
Camera.k1: 0.262383
Camera.width: 640
Camera.height: 480
evaluate: {projective: true, depth_tolerance: 0.1}
