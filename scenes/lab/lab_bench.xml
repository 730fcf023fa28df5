<?xml version="1.0" encoding="utf-8"?>
<!--
  camsim lab scene: a lab bench in the corner of a room, in METRES (scene.unit_m: 1).

  World frame: z points DOWN (gravity), so "up" is -z and a height h above the table top is z = 0.001 - h; x runs
  along the bench, y from the back wall towards the room. The origin is where camsim's checkerboard lies (its
  first inner corner): camsim compares its calibration with the truth in the board's frame, which must be the
  world frame (position_m [0, 0, 0], rotation_deg [0, 0, 0]), and views.generate looks at the board from the -z
  side of the world. A camsim target faces -z of its own frame, so with rotation_deg [0, 0, 0] it lies face up.

    table top     the plane z = 0.001, 1 mm under z = 0 where camsim's targets lie (a card's thickness, so that
                  no target coincides with the table's face); x in [-0.7, 0.9], y in [-0.55, 0.35]; 30 mm thick,
                  on four legs; 0.75 m above the floor; light beech laminate (spectral reflectance 0.18-0.55)
    floor         z = 0.75, grey 0.2
    back wall     y = -0.65, facing +y, 2.5 m high (z from 0.75 to -1.75), matte grey 0.5, with a window opening
    side wall     x = -0.9, facing +x, matte grey 0.5
    window        an area light filling the opening in the back wall: x in [0.3, 0.9], z in [-1.5, -0.9]
                  (0.6 m x 0.6 m, 0.9-1.5 m above the table top), CIE D65 daylight, facing the room
    ceiling light an area light 0.6 m x 0.3 m centred over (0.2, -0.1), 1.2 m above the table, facing down, D65
    objects       on the table top: a white mug (mug.obj: 280 triangles, 80 mm across, 95 mm high) at (0.37, 0.02),
                  a green can (cylinder and lid, 66 mm x 115 mm) at (0.28, 0.27), a red ball (sphere, radius 60 mm)
                  at (0.53, -0.18) and a blue book (cube, 220 x 150 x 40 mm) at (-0.35, -0.12)

  The board the shipped config (scenes/lab_bench.yaml) puts at the origin covers x in [-0.05, 0.25], y in
  [-0.05, 0.175] (9x6 inner corners of 25 mm, one white square of margin); its ColorChecker lies in front of it
  at (0.15, 0.25), beside the can.

  Light levels are relative: both emitters are D65, the window at 1.5 x the ceiling light's radiance, which gives
  the board about as much light from each (fewer samples are wasted on the weaker light when Mitsuba picks one of
  the two at random); camsim's scene.emitters.meter scales them to an absolute illuminance. Both are D65 because
  camsim's pipeline white balances for illumination.illuminant (default D65). The walls are mid-grey, as optics
  labs paint them: brighter walls would add interreflection, and with it path-tracing noise.

  Materials are diffuse with spectral reflectances (wavelength:value lists, nm) or uniform greys, so that no RGB
  value has to be upsampled to a spectrum (Mitsuba's spectral variants turn an <rgb> into one of the many spectra
  of that colour, which makes the render's colours depend on the upsampling).

  The sensor below is only for camera_from_scene: true (and for rendering this file with Mitsuba alone); camsim
  replaces sensor, film, sampler and integrator with its own.
-->
<scene version="3.0.0">
    <integrator type="path">
        <integer name="max_depth" value="5"/>
    </integrator>

    <sensor type="thinlens">   <!-- from the front right, 0.5 m above the table, at the board's centre -->
        <float name="fov" value="33.0"/>
        <string name="fov_axis" value="x"/>
        <float name="aperture_radius" value="0.001"/>
        <float name="focus_distance" value="0.742"/>
        <transform name="to_world">
            <lookat origin="0.35, 0.55, -0.5" target="0.1, 0.0625, 0" up="0, 0, -1"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="64"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="1280"/>
            <integer name="height" value="960"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <!-- Materials -->
    <bsdf type="diffuse" id="wall_paint">       <!-- matte mid-grey -->
        <float name="reflectance" value="0.5"/>
    </bsdf>
    <bsdf type="diffuse" id="floor_grey">
        <float name="reflectance" value="0.2"/>
    </bsdf>
    <bsdf type="diffuse" id="table_laminate">   <!-- light beech laminate -->
        <spectrum name="reflectance" value="400:0.18, 450:0.22, 500:0.28, 550:0.36, 600:0.44, 650:0.50, 700:0.53, 750:0.55"/>
    </bsdf>
    <bsdf type="diffuse" id="leg_grey">
        <float name="reflectance" value="0.10"/>
    </bsdf>
    <bsdf type="diffuse" id="mug_glaze">
        <float name="reflectance" value="0.80"/>
    </bsdf>
    <bsdf type="diffuse" id="ball_red">
        <spectrum name="reflectance" value="400:0.05, 500:0.05, 560:0.07, 590:0.20, 620:0.45, 650:0.55, 700:0.60, 750:0.60"/>
    </bsdf>
    <bsdf type="diffuse" id="book_blue">
        <spectrum name="reflectance" value="400:0.22, 450:0.30, 480:0.28, 520:0.15, 560:0.07, 600:0.05, 700:0.06, 750:0.10"/>
    </bsdf>
    <bsdf type="diffuse" id="can_green">
        <spectrum name="reflectance" value="400:0.05, 470:0.07, 500:0.18, 530:0.30, 560:0.22, 600:0.07, 700:0.05, 750:0.08"/>
    </bsdf>
    <bsdf type="diffuse" id="black">
        <float name="reflectance" value="0.0"/>
    </bsdf>

    <!-- Room: floor, the back wall around the window opening, the side wall -->
    <shape type="rectangle" id="floor">              <!-- x -0.9 .. 2.1, y -0.65 .. 2.35, facing up (-z) -->
        <transform name="to_world">
            <scale x="1.5" y="1.5"/>
            <rotate x="1" angle="180"/>
            <translate x="0.6" y="0.85" z="0.75"/>
        </transform>
        <ref id="floor_grey"/>
    </shape>
    <!-- Back wall pieces: rectangles facing +y (rotate x -90: local +z -> +y, local y -> -z) -->
    <shape type="rectangle" id="back_wall_left">     <!-- x -0.9 .. 0.3, full height -->
        <transform name="to_world">
            <scale x="0.6" y="1.25"/>
            <rotate x="1" angle="-90"/>
            <translate x="-0.3" y="-0.65" z="-0.5"/>
        </transform>
        <ref id="wall_paint"/>
    </shape>
    <shape type="rectangle" id="back_wall_right">    <!-- x 0.9 .. 2.1, full height -->
        <transform name="to_world">
            <scale x="0.6" y="1.25"/>
            <rotate x="1" angle="-90"/>
            <translate x="1.5" y="-0.65" z="-0.5"/>
        </transform>
        <ref id="wall_paint"/>
    </shape>
    <shape type="rectangle" id="back_wall_below">    <!-- under the window: z -0.9 .. 0.75 -->
        <transform name="to_world">
            <scale x="0.3" y="0.825"/>
            <rotate x="1" angle="-90"/>
            <translate x="0.6" y="-0.65" z="-0.075"/>
        </transform>
        <ref id="wall_paint"/>
    </shape>
    <shape type="rectangle" id="back_wall_above">    <!-- over the window: z -1.75 .. -1.5 -->
        <transform name="to_world">
            <scale x="0.3" y="0.125"/>
            <rotate x="1" angle="-90"/>
            <translate x="0.6" y="-0.65" z="-1.625"/>
        </transform>
        <ref id="wall_paint"/>
    </shape>
    <shape type="rectangle" id="side_wall">          <!-- x = -0.9, y -0.65 .. 2.35, facing +x (rotate y 90) -->
        <transform name="to_world">
            <scale x="1.25" y="1.5"/>
            <rotate y="1" angle="90"/>
            <translate x="-0.9" y="0.85" z="-0.5"/>
        </transform>
        <ref id="wall_paint"/>
    </shape>

    <!-- Lights -->
    <shape type="rectangle" id="window">             <!-- fills the opening, facing the room -->
        <transform name="to_world">
            <scale x="0.3" y="0.3"/>
            <rotate x="1" angle="-90"/>
            <translate x="0.6" y="-0.65" z="-1.2"/>
        </transform>
        <ref id="black"/>
        <emitter type="area">
            <spectrum type="d65" name="radiance">
                <float name="scale" value="1.5"/>
            </spectrum>
        </emitter>
    </shape>
    <shape type="rectangle" id="ceiling_light">      <!-- 1.2 m above the table, facing down (+z) -->
        <transform name="to_world">
            <scale x="0.3" y="0.15"/>
            <translate x="0.2" y="-0.1" z="-1.2"/>
        </transform>
        <ref id="black"/>
        <emitter type="area">
            <spectrum type="d65" name="radiance">
                <float name="scale" value="1.0"/>
            </spectrum>
        </emitter>
    </shape>

    <!-- Table: top (z 0.001 .. 0.031) and legs down to the floor -->
    <shape type="cube" id="table_top">
        <transform name="to_world">
            <scale x="0.8" y="0.45" z="0.015"/>
            <translate x="0.1" y="-0.1" z="0.016"/>
        </transform>
        <ref id="table_laminate"/>
    </shape>
    <shape type="cylinder" id="leg_back_left">
        <point name="p0" x="-0.65" y="-0.5" z="0.031"/>
        <point name="p1" x="-0.65" y="-0.5" z="0.75"/>
        <float name="radius" value="0.025"/>
        <ref id="leg_grey"/>
    </shape>
    <shape type="cylinder" id="leg_back_right">
        <point name="p0" x="0.85" y="-0.5" z="0.031"/>
        <point name="p1" x="0.85" y="-0.5" z="0.75"/>
        <float name="radius" value="0.025"/>
        <ref id="leg_grey"/>
    </shape>
    <shape type="cylinder" id="leg_front_left">
        <point name="p0" x="-0.65" y="0.3" z="0.031"/>
        <point name="p1" x="-0.65" y="0.3" z="0.75"/>
        <float name="radius" value="0.025"/>
        <ref id="leg_grey"/>
    </shape>
    <shape type="cylinder" id="leg_front_right">
        <point name="p0" x="0.85" y="0.3" z="0.031"/>
        <point name="p1" x="0.85" y="0.3" z="0.75"/>
        <float name="radius" value="0.025"/>
        <ref id="leg_grey"/>
    </shape>

    <!-- Objects, standing on the table top (lifted 0.5 mm, so no face coincides with it) -->
    <shape type="obj" id="mug">                      <!-- mug.obj: axis +z, base at z = 0; turned over to stand up -->
        <string name="filename" value="mug.obj"/>
        <transform name="to_world">
            <rotate x="1" angle="180"/>
            <rotate z="1" angle="-35"/>
            <translate x="0.37" y="0.02" z="0.0005"/>
        </transform>
        <ref id="mug_glaze"/>
    </shape>
    <shape type="cylinder" id="can">
        <point name="p0" x="0.28" y="0.27" z="0.0005"/>
        <point name="p1" x="0.28" y="0.27" z="-0.1145"/>
        <float name="radius" value="0.033"/>
        <ref id="can_green"/>
    </shape>
    <shape type="disk" id="can_lid">                 <!-- the disk's normal (+z) turned to face up -->
        <transform name="to_world">
            <scale value="0.033"/>
            <rotate x="1" angle="180"/>
            <translate x="0.28" y="0.27" z="-0.1145"/>
        </transform>
        <ref id="can_green"/>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="0.53" y="-0.18" z="-0.0595"/>
        <float name="radius" value="0.06"/>
        <ref id="ball_red"/>
    </shape>
    <shape type="cube" id="book">                    <!-- 220 x 150 x 40 mm, turned 15 deg -->
        <transform name="to_world">
            <scale x="0.11" y="0.075" z="0.02"/>
            <rotate z="1" angle="15"/>
            <translate x="-0.35" y="-0.12" z="-0.0195"/>
        </transform>
        <ref id="book_blue"/>
    </shape>
</scene>
