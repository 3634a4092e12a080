"""A plugin that fails while it registers itself: every command says so in one line."""
raise RuntimeError("this plugin is broken on purpose")
