"""The live authoring loop (`statematch play`): a loopback web server running a graph's character with hot reload.

`bindings` and `session` are plain Python; `server` needs the `serve` extra (aiohttp).
"""
