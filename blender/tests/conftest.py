"""The Blender tests run in a fresh bpy session (the `bpy` module from the package index, as
.ci/test installs it) with a user folder of their own, so that nothing of the machine's Blender
set-up is read or changed. BLENDER_USER_RESOURCES must be set before bpy is imported."""

import os
import tempfile

os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="obbcage-blender-user-")
