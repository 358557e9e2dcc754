"""The panel helpers every ImGui panel module shares (app.ui, app.control_ui, app.quality_ui): placement and width
of a panel, wrapped text, labelled widget widths, and the rectangles layout and input tests read back."""

from __future__ import annotations

from imgui_bundle import imgui

from app.state import AppState

PANEL_W = 340
MIN_PANEL_W = 220   # narrow displays: two side panels share the width down to this, text wraps inside them
RED = imgui.ImVec4(1.0, 0.35, 0.3, 1.0)
YELLOW = imgui.ImVec4(1.0, 0.85, 0.2, 1.0)


def panel_width() -> float:
    """PANEL_W, or less on a narrow display so that a left and a right panel leave the middle free."""
    return float(min(PANEL_W, max(MIN_PANEL_W, (imgui.get_io().display_size.x - 40) / 2)))


def panel(title: str, x: float, y: float, h: float = 0.0, state: AppState | None = None,
          below: str | None = None) -> bool:
    """A panel at (x, y) on first use; panel_width() wide, and with h = 0 as high as its content, every frame (the
    content grows once the data has loaded). With `state`, its rectangle goes into state.panel_rects, and a panel
    `below` another one is pushed down whenever that one grows over it (wrapped text makes panels taller)."""
    imgui.set_next_window_pos(imgui.ImVec2(x, y), imgui.Cond_.first_use_ever)
    if state is not None and below in state.panel_rects and title in state.panel_rects:
        ax0, ay0, ax1, ay1 = state.panel_rects[below][:4]
        x0, y0, x1, _ = state.panel_rects[title][:4]
        if x0 < ax1 and ax0 < x1 and ay0 <= y0 < ay1 + 10:
            imgui.set_next_window_pos(imgui.ImVec2(x0, ay1 + 10), imgui.Cond_.always)
    imgui.set_next_window_size(imgui.ImVec2(panel_width(), h),
                               imgui.Cond_.always if h == 0 else imgui.Cond_.first_use_ever)
    expanded, _ = imgui.begin(title)
    if state is not None:
        remember_panel(state, title)
    return expanded


def remember_panel(state: AppState, title: str) -> None:
    """The current window's rectangle and its ideal content size (as wide as its widest unwrapped item): layout
    tests check that the panels stay on screen and that no text runs past a panel's edge."""
    pos, size = imgui.get_window_pos(), imgui.get_window_size()
    ideal = imgui.internal.get_current_window().content_size_ideal
    state.panel_rects[title] = (pos.x, pos.y, pos.x + size.x, pos.y + size.y, ideal.x, ideal.y)


def push_width_for_label(label: str) -> None:
    """Widgets as wide as leaves room for `label` to their right (the longest label of the group): on a narrow
    panel the labels are not cut. Pair with imgui.pop_item_width()."""
    label_w = imgui.calc_text_size(label).x + imgui.get_style().item_inner_spacing.x
    imgui.push_item_width(max(60.0, min(imgui.calc_item_width(), imgui.get_content_region_avail().x - label_w)))


def wrapped_text(text: str, color=None) -> None:
    """Text wrapped at the panel's edge (never cut), optionally coloured."""
    if color is not None:
        imgui.push_style_color(imgui.Col_.text, color)
    imgui.text_wrapped(text)
    if color is not None:
        imgui.pop_style_color()


def remember_rect(state: AppState, name: str) -> None:
    """Store the bar of the last slider (without its label) so input tests can aim at it."""
    lo = imgui.get_item_rect_min()
    hi = imgui.get_item_rect_max()
    state.widget_rects[name] = (lo.x, lo.y, lo.x + imgui.calc_item_width(), hi.y)


def same_line_if_fits(label: str) -> None:
    """imgui.same_line() when a checkbox or radio button labelled `label` still fits on the current row."""
    style = imgui.get_style()
    width = imgui.get_frame_height() + style.item_inner_spacing.x + imgui.calc_text_size(label).x
    right = imgui.get_window_pos().x + imgui.get_window_size().x - style.window_padding.x
    if imgui.get_item_rect_max().x + style.item_spacing.x + width <= right:
        imgui.same_line()
