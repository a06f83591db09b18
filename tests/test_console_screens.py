"""The console's dialogs on their own (no robot): the state dialog survives a quit."""

from __future__ import annotations

import asyncio

from textual.app import App

from labconsole.screens import ConfirmStateScreen
from tests.test_console_support import run_async

DOMAINS = {"gripper": ["empty", "nunc"], "holding": ["false", "true"]}


@run_async
async def test_quitting_while_the_state_dialog_opens_ends_cleanly():
    # the console opens this dialog by itself when an abort leaves attributes unknown;
    # quitting in that moment crashed in Textual's Select (its option list already gone)
    # before StateSelect; 5 of 40 of these quits failed then
    for loops in range(40):
        app: App[None] = App()
        async with app.run_test() as pilot:
            await pilot.pause()
            app.push_screen(ConfirmStateScreen(list(DOMAINS), DOMAINS))
            for _ in range(loops % 8):
                await asyncio.sleep(0)
            assert isinstance(app.screen_stack[-1], ConfirmStateScreen)
        # leaving run_test re-raises whatever the app raised while it quit


@run_async
async def test_the_state_dialog_offers_each_attributes_values():
    app: App[None] = App()
    async with app.run_test() as pilot:
        app.push_screen(ConfirmStateScreen(list(DOMAINS), DOMAINS))
        await pilot.pause()
        screen = app.screen
        assert isinstance(screen, ConfirmStateScreen)
        for attr, values in DOMAINS.items():
            overlay = screen.query_one(f"#attr-{attr}").query_one("SelectOverlay")
            offered = [str(overlay.get_option_at_index(i).prompt)
                       for i in range(overlay.option_count)]
            assert offered == [f"state {attr}", *values]
