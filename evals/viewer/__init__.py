"""The offline run viewer: the page, its data and the bench view."""
