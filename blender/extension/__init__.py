"""obbcage for Blender: a verified cage of a mesh, and a bound Mesh Deform, in one click.

The operators (operators.py) are in the 3D View's Object menu (obbcage) and in the sidebar's
obbcage tab. They call the obbcage Python module, bundled as a wheel, in-process.
"""

from __future__ import annotations

import bpy

from . import operators


class VIEW3D_MT_obbcage(bpy.types.Menu):
    bl_idname = "VIEW3D_MT_obbcage"
    bl_label = "obbcage"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        layout.operator(operators.OBJECT_OT_obbcage_generate.bl_idname)
        layout.operator(operators.OBJECT_OT_obbcage_generate_bind.bl_idname)
        layout.separator()
        layout.operator(operators.OBJECT_OT_obbcage_check.bl_idname)
        layout.operator(operators.OBJECT_OT_obbcage_rebind.bl_idname)


class VIEW3D_PT_obbcage(bpy.types.Panel):
    bl_idname = "VIEW3D_PT_obbcage"
    bl_label = "obbcage"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "obbcage"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        column = layout.column(align=True)
        column.operator(operators.OBJECT_OT_obbcage_generate.bl_idname, icon="MOD_LATTICE")
        column.operator(operators.OBJECT_OT_obbcage_generate_bind.bl_idname,
                        icon="MOD_MESHDEFORM")
        column = layout.column(align=True)
        column.operator(operators.OBJECT_OT_obbcage_check.bl_idname, icon="CHECKMARK")
        column.operator(operators.OBJECT_OT_obbcage_rebind.bl_idname, icon="FILE_REFRESH")
        layout.label(text="Check: select the cage, then the model")


def menu_entry(self: bpy.types.Menu, context: bpy.types.Context) -> None:
    self.layout.separator()
    self.layout.menu(VIEW3D_MT_obbcage.bl_idname)


classes = (*operators.classes, VIEW3D_MT_obbcage, VIEW3D_PT_obbcage)


def register() -> None:
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.VIEW3D_MT_object.append(menu_entry)


def unregister() -> None:
    bpy.types.VIEW3D_MT_object.remove(menu_entry)
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
