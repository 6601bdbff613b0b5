width: 640
height: 480
fx: -5
fy: 500
cx: 320
cy: 240
