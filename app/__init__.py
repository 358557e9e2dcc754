"""mg's viewer and recorder: everything that draws. Reads mgcore's arrays; never computes motion itself.

- `renderer` (moderngl scene: ground, body capsules, shadow, overlays), `meshes`, `camera`, `programs` (GLSL files
  in ../shaders loaded by name), `scene` (the character model and one frame's arrays);
- `imgui_renderer` (ImGui 1.92 draw data on moderngl), `ui` (panels as `gui_x(state)` plus the callbacks that
  widgets, keys and scripts share), `state` (AppState, the one object of UI state);
- `loader` (clips, body, momenta, cached database), `session` (the core walker on the current graph, advanced by
  wall time; background graph rebuilds and live average distance), `frame` (one displayed frame);
- `viewer` (`mg view`: glfw window) and `record` (`mg record`: EGL, offscreen, deterministic).
"""
