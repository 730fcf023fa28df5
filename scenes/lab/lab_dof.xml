<?xml version="1.0" encoding="utf-8"?>
<!--
  camsim lab scene for depth-of-field studies: the lab bench (lab_bench.xml, METRES, z DOWN; its comment describes
  the room) with, added here,

    case      a dark grey instrument case standing on the table, 160 mm wide (x), 60 mm deep (y), 200 mm high, its
              front face at y = 0.18 facing the room (+y): flat and uniform, so its vertical edges against the
              back wall 0.83 m behind it are clean depth edges (the near side's blur is the c map's, module
              camsim.studies.depth_edges)
    softbox   a 0.4 m x 0.4 m D65 area light 1.2 m in front of the case, 0.35 m above the table, facing it: it
              lights the case's front face and the back wall evenly (from the ceiling light and the window alone
              the front face would see only the room's interreflection)

  scenes/dof_lab.yaml looks at the case from 0.82 m, 0.12 m above the table, with a 16 mm lens.
-->
<scene version="3.0.0">
    <include filename="lab_bench.xml"/>

    <bsdf type="diffuse" id="case_grey">
        <float name="reflectance" value="0.10"/>
    </bsdf>
    <shape type="cube" id="case">                    <!-- x -0.03 .. 0.13, y 0.12 .. 0.18, z -0.2005 .. -0.0005 -->
        <transform name="to_world">
            <scale x="0.08" y="0.03" z="0.1"/>
            <translate x="0.05" y="0.15" z="-0.1005"/>
        </transform>
        <ref id="case_grey"/>
    </shape>
    <shape type="rectangle" id="softbox">            <!-- facing -y (rotate x 90: local +z -> -y) -->
        <transform name="to_world">
            <scale x="0.2" y="0.2"/>
            <rotate x="1" angle="90"/>
            <translate x="0.1" y="1.38" z="-0.35"/>
        </transform>
        <ref id="black"/>
        <emitter type="area">
            <spectrum type="d65" name="radiance">
                <float name="scale" value="2.0"/>
            </spectrum>
        </emitter>
    </shape>
</scene>
