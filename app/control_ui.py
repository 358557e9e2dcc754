"""The Control panel (graph / matching, random / path / goal / steer, min time between transitions, footskate cleanup)
and the
viewer's control input: goal clicks, path strokes, steering keys and the gamepad stick.

As in app/ui.py, widgets and input only call the callbacks of app/control_actions.py, which edit the AppState;
app/control_session.py turns the state into mgcore.synthesis.control requests once per frame.
"""

from __future__ import annotations

import math

import numpy as np
from imgui_bundle import imgui

from app.control_actions import (
    set_cleanup,
    set_control_mode,
    set_goal,
    set_method,
    set_min_transition,
    set_momentum_weight,
    set_path,
    set_steer,
)
from app.state import CONTROL_MODES, METHODS, MIN_TRANSITION_RANGE, MOMENTUM_WEIGHT_RANGE, STEER_SPEED_RANGE, AppState
from app.widgets import YELLOW, panel, push_width_for_label, wrapped_text

MODE_HINTS = {
    "random": "walks at random over the graph",
    "path": "drag on the ground to draw a path (Ctrl + drag orbits)",
    "goal": "click the ground to set a goal",
    "steer": "W A S D / arrow keys (relative to the camera) or a gamepad's left stick",
}


# -- the panel -------------------------------------------------------------------------------------------------------
def gui_control(state: AppState, viewport_w: float) -> None:
    """The Control panel, in the left column under the Graph panel (pushed down as that one grows): the middle stays
    free for the scene."""
    graph = state.panel_rects.get("Graph")
    if panel("Control", 10, graph[3] + 10 if graph else 380, state=state, below="Graph"):
        for n, method in enumerate(METHODS):
            if n:
                imgui.same_line()
            if imgui.radio_button(f"{method}##method", state.method == method):
                set_method(state, method)
        if imgui.is_item_hovered():
            imgui.set_tooltip("graph: walk the motion graph; matching: motion matching over every frame")
        if state.method == "matching":
            push_width_for_label("momentum w")
            changed, v = imgui.slider_float("momentum w", state.momentum_weight, *MOMENTUM_WEIGHT_RANGE, "%.2f")
            if imgui.is_item_hovered():
                imgui.set_tooltip("weight of the whole-body momentum features (0: classic matching)")
            imgui.pop_item_width()
            if changed:
                set_momentum_weight(state, v)
        imgui.separator()
        for n, mode in enumerate(CONTROL_MODES):
            if n:
                imgui.same_line()
            if imgui.radio_button(mode, state.control_mode == mode):
                set_control_mode(state, mode)
        wrapped_text(MODE_HINTS[state.control_mode])
        mode = state.control_mode
        if mode == "goal":
            g = state.goal_xz
            wrapped_text("goal: none yet" if g is None else f"goal: x {g[0]:.2f}  z {g[1]:.2f} m"
                  + ("   reached" if state.control_reached else ""))
            if g is not None and not math.isnan(state.path_error_m):
                wrapped_text(f"distance to the goal: {state.path_error_m:.2f} m")
        elif mode == "path":
            p = state.path_xz
            if p is None:
                wrapped_text("path: none yet")
            else:
                length = float(np.sum(np.linalg.norm(np.diff(np.asarray(p), axis=0), axis=1)))
                reached = "   end reached" if state.control_reached else ""
                wrapped_text(f"path: {len(p)} points, {length:.1f} m{reached}")
            err = state.path_error_m
            wrapped_text("path error: " + ("-" if math.isnan(err) else f"{err:.2f} m")
                  + ("" if math.isnan(state.path_error_mean_m) else
                     f"  (mean {state.path_error_mean_m:.2f}, max {state.path_error_max_m:.2f})"))
        elif mode == "steer":
            d = state.steer_xz
            wrapped_text(f"direction: dx {d[0]:+.2f}  dz {d[1]:+.2f}")
            push_width_for_label("speed m/s")
            changed, v = imgui.slider_float("speed m/s", state.steer_speed_m_s, *STEER_SPEED_RANGE, "%.2f")
            imgui.pop_item_width()
            if changed:
                set_steer(state, state.steer_xz, v)
        if mode in ("goal", "path") and imgui.button("clear"):
            if mode == "goal":
                state.goal_xz = None
            else:
                state.path_xz = None
            set_control_mode(state, "random")
        imgui.separator()
        push_width_for_label("min gap s")
        changed, v = imgui.slider_float("min gap s", state.min_transition_s, *MIN_TRANSITION_RANGE, "%.1f")
        if imgui.is_item_hovered():
            imgui.set_tooltip("minimum time between transitions (s), from the walk's next node on")
        lo, hi = imgui.get_item_rect_min(), imgui.get_item_rect_max()
        state.widget_rects["min_transition_s"] = (lo.x, lo.y, lo.x + imgui.calc_item_width(), hi.y)
        imgui.pop_item_width()
        if changed:
            set_min_transition(state, v)
        changed, on = imgui.checkbox("footskate cleanup", state.cleanup)
        if changed:
            set_cleanup(state, on)
        if state.control_message:
            wrapped_text(state.control_message, YELLOW)
    imgui.end()


# -- mouse, keys and gamepad (the viewer) ------------------------------------------------------------------------------
CLICK_MAX_MOVE_PX = 5.0   # a press and release closer than this is a click (a goal), farther a drag (orbit)
STEER_KEY_NAMES = {"w": "w", "a": "a", "s": "s", "d": "d", "up_arrow": "up", "down_arrow": "down",
                   "left_arrow": "left", "right_arrow": "right"}


class ControlInput:
    """The viewer's control input, read from ImGui's IO once per frame (before the camera reacts):
    goal mode: a left click on the ground sets the goal (a drag still orbits); path mode: a left drag on the ground
    draws the path, set on release (Ctrl + drag orbits); W A S D in any mode, the arrows in steer mode, and a
    gamepad's left stick steer relative to the camera. `handle` returns True when it used the left mouse button."""

    def __init__(self):
        self._press_px: tuple[float, float] | None = None

    def handle(self, state: AppState, camera, gamepad_axes: tuple[float, float] | None = None) -> bool:
        from app.control_input import extend_stroke, pick_ground, steer_from_keys, steer_from_stick

        io = imgui.get_io()
        size = (io.display_size.x, io.display_size.y)
        mouse = (io.mouse_pos.x, io.mouse_pos.y)
        used = False
        if not io.want_capture_mouse:
            if imgui.is_mouse_clicked(0):
                self._press_px = mouse
            if state.control_mode == "path" and not io.key_ctrl:
                if imgui.is_mouse_clicked(0):
                    state.drawing_xz = []
                if state.drawing_xz is not None and imgui.is_mouse_down(0):
                    p = pick_ground(camera, *mouse, size)
                    if p is not None:
                        state.drawing_xz = extend_stroke(np.asarray(state.drawing_xz).reshape(-1, 2), p).tolist()
                    used = True
            elif state.control_mode == "goal" and imgui.is_mouse_released(0) and self._press_px is not None:
                moved = np.hypot(mouse[0] - self._press_px[0], mouse[1] - self._press_px[1])
                p = pick_ground(camera, *mouse, size) if moved < CLICK_MAX_MOVE_PX else None
                if p is not None:
                    set_goal(state, p)
        if state.drawing_xz is not None and not imgui.is_mouse_down(0):   # the stroke ends, wherever the mouse is
            stroke = state.drawing_xz
            state.drawing_xz = None
            if len(stroke) >= 2:
                set_path(state, stroke)
            used = True
        if imgui.is_mouse_released(0):
            self._press_px = None
        if not io.want_capture_keyboard:
            held = {name for key, name in STEER_KEY_NAMES.items() if imgui.is_key_down(getattr(imgui.Key, key))}
            if state.control_mode != "steer":
                held -= {"up", "down", "left", "right"}   # the arrows step frames outside steer mode
            d = steer_from_keys(held, camera.yaw_rad)
            if d is not None:
                set_steer(state, d)
        if gamepad_axes is not None:
            d, deflection = steer_from_stick(*gamepad_axes, camera.yaw_rad)
            if d is not None:
                lo, hi = STEER_SPEED_RANGE
                set_steer(state, d, lo + deflection * (hi - lo))
        return used
