"""What every MEE panel shares: its place in the 3D viewport's sidebar."""


class MEESidebar:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "MEE"
