<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-22T09:43:10.129682+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="ros_ws/src/ttcx_sim_bridge/scenarios/flatbush_paper_route/flatbush_paper_route.nod.xml"/>
        <edge-files value="ros_ws/src/ttcx_sim_bridge/scenarios/flatbush_paper_route/flatbush_paper_route.edg.xml"/>
    </input>

    <output>
        <output-file value="ros_ws/src/ttcx_sim_bridge/scenarios/flatbush_paper_route/flatbush_paper_route.net.xml"/>
        <output.street-names value="false"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <tls_building>
        <tls.default-type value="actuated"/>
    </tls_building>

    <junctions>
        <no-internal-links value="false"/>
        <no-turnarounds value="true"/>
        <junctions.corner-detail value="0"/>
    </junctions>

    <report>
        <no-warnings value="true"/>
    </report>

</netconvertConfiguration>
-->

<net version="1.20" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="-250.00,-200.00,450.00,900.00" origBoundary="-250.00,-200.00,450.00,900.00" projParameter="!"/>

    <edge id=":1_0" function="internal">
        <lane id=":1_0_0" index="0" speed="11.18" length="40.38" shape="-8.00,44.67 -8.35,27.46 -9.42,15.22 -11.19,7.94 -13.68,5.63"/>
    </edge>
    <edge id=":1_1" function="internal">
        <lane id=":1_1_0" index="0" speed="11.18" length="55.65" shape="-8.00,44.67 -8.00,-10.99"/>
        <lane id=":1_1_1" index="1" speed="11.18" length="55.65" shape="-4.80,44.67 -4.80,-10.99"/>
        <lane id=":1_1_2" index="2" speed="11.18" length="55.65" shape="-1.60,44.67 -1.60,-10.99"/>
    </edge>
    <edge id=":1_4" function="internal">
        <lane id=":1_4_0" index="0" speed="5.60" length="11.85" shape="12.82,43.53 10.71,39.98 9.20,38.99 8.30,40.55 8.00,44.67"/>
    </edge>
    <edge id=":1_5" function="internal">
        <lane id=":1_5_0" index="0" speed="14.53" length="49.55" shape="12.82,43.53 3.38,25.42 -4.21,12.53 -9.95,4.87 -13.85,2.43"/>
    </edge>
    <edge id=":1_6" function="internal">
        <lane id=":1_6_0" index="0" speed="14.53" length="57.26" shape="12.82,43.53 6.74,31.46 -0.11,16.86 -5.69,1.97 -8.00,-10.99"/>
        <lane id=":1_6_1" index="1" speed="14.53" length="57.26" shape="15.68,42.10 9.65,30.25 2.93,16.15 -2.54,1.75 -4.80,-10.99"/>
        <lane id=":1_6_2" index="2" speed="14.53" length="57.26" shape="18.54,40.67 12.57,29.04 5.96,15.43 0.60,1.52 -1.60,-10.99"/>
    </edge>
    <edge id=":1_9" function="internal">
        <lane id=":1_9_0" index="0" speed="6.53" length="9.51" shape="-14.28,-5.67 -11.53,-5.86 -9.57,-6.81 -8.39,-8.52 -8.00,-10.99"/>
    </edge>
    <edge id=":1_10" function="internal">
        <lane id=":1_10_0" index="0" speed="11.18" length="27.66" shape="-14.11,-2.45 -5.83,0.92 0.07,9.90 1.96,17.66"/>
        <lane id=":1_10_1" index="1" speed="11.18" length="18.68" shape="-14.11,-2.45 -7.23,0.85 -2.33,9.80 -2.16,10.63"/>
    </edge>
    <edge id=":1_12" function="internal">
        <lane id=":1_12_0" index="0" speed="11.18" length="27.24" shape="1.96,17.66 3.62,24.48 4.80,44.67"/>
        <lane id=":1_12_1" index="1" speed="11.18" length="34.33" shape="-2.16,10.63 0.62,24.41 1.60,44.67"/>
    </edge>
    <edge id=":2_0" function="internal">
        <lane id=":2_0_0" index="0" speed="8.98" length="13.87" shape="-8.00,257.84 -8.43,253.89 -9.72,250.76 -11.86,248.45 -14.87,246.95"/>
    </edge>
    <edge id=":2_1" function="internal">
        <lane id=":2_1_0" index="0" speed="11.18" length="18.25" shape="-8.00,257.84 -8.00,239.59"/>
        <lane id=":2_1_1" index="1" speed="11.18" length="18.25" shape="-4.80,257.84 -4.80,239.59"/>
        <lane id=":2_1_2" index="2" speed="11.18" length="18.25" shape="-1.60,257.84 -1.60,239.59"/>
    </edge>
    <edge id=":2_4" function="internal">
        <lane id=":2_4_0" index="0" speed="11.18" length="18.25" shape="8.00,239.59 8.00,257.84"/>
        <lane id=":2_4_1" index="1" speed="11.18" length="18.25" shape="4.80,239.59 4.80,257.84"/>
        <lane id=":2_4_2" index="2" speed="11.18" length="18.25" shape="1.60,239.59 1.60,257.84"/>
    </edge>
    <edge id=":2_7" function="internal">
        <lane id=":2_7_0" index="0" speed="8.92" length="3.68" shape="1.60,239.59 0.88,243.20"/>
    </edge>
    <edge id=":2_13" function="internal">
        <lane id=":2_13_0" index="0" speed="8.92" length="18.43" shape="0.88,243.20 0.57,244.77 -2.52,247.73 -7.66,248.45 -14.87,246.95"/>
    </edge>
    <edge id=":2_8" function="internal">
        <lane id=":2_8_0" index="0" speed="5.94" length="9.09" shape="-13.90,243.90 -11.32,244.33 -9.47,243.76 -8.37,242.18 -8.00,239.59"/>
    </edge>
    <edge id=":2_9" function="internal">
        <lane id=":2_9_0" index="0" speed="11.18" length="24.56" shape="-13.90,243.90 -5.72,247.00 0.13,250.36 3.63,253.97 4.80,257.84"/>
    </edge>
    <edge id=":2_10" function="internal">
        <lane id=":2_10_0" index="0" speed="5.93" length="12.25" shape="-13.91,253.84 -10.53,252.03 -9.56,250.28 -11.01,248.59 -14.87,246.95"/>
    </edge>
    <edge id=":2_11" function="internal">
        <lane id=":2_11_0" index="0" speed="10.55" length="18.06" shape="-13.91,253.84 -9.92,251.58 -7.08,248.46 -5.37,244.46 -4.80,239.59"/>
    </edge>
    <edge id=":2_12" function="internal">
        <lane id=":2_12_0" index="0" speed="8.27" length="19.68" shape="-13.91,253.84 -7.12,251.76 -2.28,251.74 0.63,253.76 1.60,257.84"/>
    </edge>
    <edge id=":3_0" function="internal">
        <lane id=":3_0_0" index="0" speed="14.53" length="15.66" shape="147.11,308.24 145.53,304.13 143.57,301.72 141.32,299.41 138.87,295.62"/>
        <lane id=":3_0_1" index="1" speed="14.53" length="15.66" shape="150.22,307.46 148.58,303.16 146.58,300.60 144.27,298.16 141.73,294.19"/>
        <lane id=":3_0_2" index="2" speed="14.53" length="15.66" shape="150.22,307.46 149.03,302.93 148.01,299.89 146.69,296.95 144.59,292.76"/>
    </edge>
    <edge id=":3_3" function="internal">
        <lane id=":3_3_0" index="0" speed="7.32" length="8.01" shape="137.10,302.98 138.49,300.99 139.25,299.10 139.37,297.31 138.87,295.62"/>
        <lane id=":3_3_1" index="1" speed="8.74" length="11.73" shape="139.56,305.03 141.48,302.22 142.47,299.47 142.56,296.80 141.73,294.19"/>
        <lane id=":3_3_2" index="2" speed="9.96" length="15.45" shape="142.02,307.07 144.46,303.44 145.70,299.85 145.75,296.29 144.59,292.76"/>
    </edge>
    <edge id=":4_0" function="internal">
        <lane id=":4_0_0" index="0" speed="11.18" length="23.00" shape="-8.00,472.48 -8.00,449.48"/>
        <lane id=":4_0_1" index="1" speed="11.18" length="23.00" shape="-4.80,472.48 -4.80,449.48"/>
        <lane id=":4_0_2" index="2" speed="11.18" length="23.00" shape="-1.60,472.48 -1.60,449.48"/>
    </edge>
    <edge id=":4_3" function="internal">
        <lane id=":4_3_0" index="0" speed="14.53" length="3.31" shape="-1.60,472.48 -0.88,469.25"/>
        <lane id=":4_3_1" index="1" speed="14.53" length="2.67" shape="-1.60,472.48 -0.87,469.91"/>
    </edge>
    <edge id=":4_9" function="internal">
        <lane id=":4_9_0" index="0" speed="14.53" length="23.87" shape="-0.88,469.25 -0.03,465.46 4.03,461.86 9.64,458.82 15.85,453.48"/>
        <lane id=":4_9_1" index="1" speed="14.53" length="25.20" shape="-0.87,469.91 0.33,465.73 5.22,462.87 11.67,460.58 18.31,455.53"/>
    </edge>
    <edge id=":4_5" function="internal">
        <lane id=":4_5_0" index="0" speed="5.46" length="10.08" shape="8.00,449.48 8.34,452.76 9.35,454.18 11.03,453.74 13.39,451.44"/>
    </edge>
    <edge id=":4_6" function="internal">
        <lane id=":4_6_0" index="0" speed="11.18" length="23.00" shape="8.00,449.48 8.00,472.48"/>
        <lane id=":4_6_1" index="1" speed="11.18" length="23.00" shape="4.80,449.48 4.80,472.48"/>
        <lane id=":4_6_2" index="2" speed="11.18" length="23.00" shape="1.60,449.48 1.60,472.48"/>
    </edge>
    <edge id=":5_0" function="internal">
        <lane id=":5_0_0" index="0" speed="11.18" length="12.84" shape="253.12,704.80 240.28,704.80"/>
        <lane id=":5_0_1" index="1" speed="11.18" length="12.84" shape="253.12,701.60 240.28,701.60"/>
    </edge>
    <edge id=":5_2" function="internal">
        <lane id=":5_2_0" index="0" speed="7.85" length="11.08" shape="253.12,701.60 249.69,701.29 247.06,700.35 245.23,698.78 244.20,696.58"/>
        <lane id=":5_2_1" index="1" speed="7.10" length="8.91" shape="253.12,701.60 251.12,701.24 249.48,700.15 248.21,698.34 247.30,695.81"/>
    </edge>
    <edge id=":6_0" function="internal">
        <lane id=":6_0_0" index="0" speed="11.18" length="14.40" shape="-8.00,710.40 -8.00,696.00"/>
        <lane id=":6_0_1" index="1" speed="11.18" length="14.40" shape="-4.80,710.40 -4.80,696.00"/>
        <lane id=":6_0_2" index="2" speed="11.18" length="14.40" shape="-1.60,710.40 -1.60,696.00"/>
    </edge>
    <edge id=":6_3" function="internal">
        <lane id=":6_3_0" index="0" speed="6.51" length="9.03" shape="13.60,704.80 11.15,705.15 9.40,706.20 8.35,707.95 8.00,710.40"/>
        <lane id=":6_3_1" index="1" speed="8.00" length="14.19" shape="13.60,701.60 9.75,702.15 7.00,703.80 5.35,706.55 4.80,710.40"/>
    </edge>
    <edge id=":6_5" function="internal">
        <lane id=":6_5_0" index="0" speed="9.51" length="20.48" shape="13.60,701.60 5.55,701.25 -0.20,700.20 -3.65,698.45 -4.80,696.00"/>
        <lane id=":6_5_1" index="1" speed="8.83" length="17.50" shape="13.60,701.60 6.95,701.25 2.20,700.20 -0.65,698.45 -1.60,696.00"/>
    </edge>
    <edge id=":6_7" function="internal">
        <lane id=":6_7_0" index="0" speed="11.18" length="14.40" shape="8.00,696.00 8.00,710.40"/>
        <lane id=":6_7_1" index="1" speed="11.18" length="14.40" shape="4.80,696.00 4.80,710.40"/>
        <lane id=":6_7_2" index="2" speed="11.18" length="14.40" shape="1.60,696.00 1.60,710.40"/>
    </edge>

    <edge id="1-2" from="1" to="2" priority="2" length="250.00">
        <lane id="1-2_0" index="0" speed="11.18" length="250.00" shape="8.00,44.67 8.00,239.59"/>
        <lane id="1-2_1" index="1" speed="11.18" length="250.00" shape="4.80,44.67 4.80,239.59"/>
        <lane id="1-2_2" index="2" speed="11.18" length="250.00" shape="1.60,44.67 1.60,239.59"/>
    </edge>
    <edge id="1-70" from="1" to="70" priority="1" length="250.45">
        <lane id="1-70_0" index="0" speed="11.18" length="250.45" shape="-13.68,5.63 -249.71,19.79"/>
        <lane id="1-70_1" index="1" speed="11.18" length="250.45" shape="-13.85,2.43 -249.90,16.60"/>
    </edge>
    <edge id="1-8" from="1" to="8" priority="2" length="200.00">
        <lane id="1-8_0" index="0" speed="11.18" length="200.00" shape="-8.00,-10.99 -8.00,-200.00"/>
        <lane id="1-8_1" index="1" speed="11.18" length="200.00" shape="-4.80,-10.99 -4.80,-200.00"/>
        <lane id="1-8_2" index="2" speed="11.18" length="200.00" shape="-1.60,-10.99 -1.60,-200.00"/>
    </edge>
    <edge id="10-2" from="10" to="2" priority="1" length="230.87">
        <lane id="10-2_0" index="0" speed="11.18" length="230.87" shape="-219.51,178.48 -13.90,243.90"/>
    </edge>
    <edge id="11-5" from="11" to="5" priority="1" length="200.00">
        <lane id="11-5_0" index="0" speed="11.18" length="200.00" shape="450.00,704.80 253.12,704.80"/>
        <lane id="11-5_1" index="1" speed="11.18" length="200.00" shape="450.00,701.60 253.12,701.60"/>
    </edge>
    <edge id="12-6" from="12" to="6" priority="2" length="200.00">
        <lane id="12-6_0" index="0" speed="11.18" length="200.00" shape="-8.00,900.00 -8.00,710.40"/>
        <lane id="12-6_1" index="1" speed="11.18" length="200.00" shape="-4.80,900.00 -4.80,710.40"/>
        <lane id="12-6_2" index="2" speed="11.18" length="200.00" shape="-1.60,900.00 -1.60,710.40"/>
    </edge>
    <edge id="2-1" from="2" to="1" priority="2" length="250.00">
        <lane id="2-1_0" index="0" speed="11.18" length="250.00" shape="-8.00,239.59 -8.00,44.67"/>
        <lane id="2-1_1" index="1" speed="11.18" length="250.00" shape="-4.80,239.59 -4.80,44.67"/>
        <lane id="2-1_2" index="2" speed="11.18" length="250.00" shape="-1.60,239.59 -1.60,44.67"/>
    </edge>
    <edge id="2-10" from="2" to="10" priority="1" length="230.87">
        <lane id="2-10_0" index="0" speed="11.18" length="230.87" shape="-14.87,246.95 -220.49,181.52"/>
    </edge>
    <edge id="2-4" from="2" to="4" priority="2" length="230.00">
        <lane id="2-4_0" index="0" speed="11.18" length="230.00" shape="8.00,257.84 8.00,449.48"/>
        <lane id="2-4_1" index="1" speed="11.18" length="230.00" shape="4.80,257.84 4.80,449.48"/>
        <lane id="2-4_2" index="2" speed="11.18" length="230.00" shape="1.60,257.84 1.60,449.48"/>
    </edge>
    <edge id="3-1" from="3" to="1" priority="2" length="335.41">
        <lane id="3-1_0" index="0" speed="17.88" length="335.41" shape="138.87,295.62 12.82,43.53"/>
        <lane id="3-1_1" index="1" speed="17.88" length="335.41" shape="141.73,294.19 15.68,42.10"/>
        <lane id="3-1_2" index="2" speed="17.88" length="335.41" shape="144.59,292.76 18.54,40.67"/>
    </edge>
    <edge id="4-2" from="4" to="2" priority="2" length="230.00">
        <lane id="4-2_0" index="0" speed="11.18" length="230.00" shape="-8.00,449.48 -8.00,257.84"/>
        <lane id="4-2_1" index="1" speed="11.18" length="230.00" shape="-4.80,449.48 -4.80,257.84"/>
        <lane id="4-2_2" index="2" speed="11.18" length="230.00" shape="-1.60,449.48 -1.60,257.84"/>
    </edge>
    <edge id="4-3" from="4" to="3" priority="2" length="234.31">
        <lane id="4-3_0" index="0" speed="17.88" length="234.31" shape="13.39,451.44 137.10,302.98"/>
        <lane id="4-3_1" index="1" speed="17.88" length="234.31" shape="15.85,453.48 139.56,305.03"/>
        <lane id="4-3_2" index="2" speed="17.88" length="234.31" shape="18.31,455.53 142.02,307.07"/>
    </edge>
    <edge id="4-6" from="4" to="6" priority="2" length="220.00">
        <lane id="4-6_0" index="0" speed="11.18" length="220.00" shape="8.00,472.48 8.00,696.00"/>
        <lane id="4-6_1" index="1" speed="11.18" length="220.00" shape="4.80,472.48 4.80,696.00"/>
        <lane id="4-6_2" index="2" speed="11.18" length="220.00" shape="1.60,472.48 1.60,696.00"/>
    </edge>
    <edge id="5-3" from="5" to="3" priority="1" length="412.31">
        <lane id="5-3_0" index="0" speed="11.18" length="412.31" shape="244.20,696.58 147.11,308.24"/>
        <lane id="5-3_1" index="1" speed="11.18" length="412.31" shape="247.30,695.81 150.22,307.46"/>
    </edge>
    <edge id="5-6" from="5" to="6" priority="1" length="250.00">
        <lane id="5-6_0" index="0" speed="11.18" length="250.00" shape="240.28,704.80 13.60,704.80"/>
        <lane id="5-6_1" index="1" speed="11.18" length="250.00" shape="240.28,701.60 13.60,701.60"/>
    </edge>
    <edge id="6-12" from="6" to="12" priority="2" length="200.00">
        <lane id="6-12_0" index="0" speed="11.18" length="200.00" shape="8.00,710.40 8.00,900.00"/>
        <lane id="6-12_1" index="1" speed="11.18" length="200.00" shape="4.80,710.40 4.80,900.00"/>
        <lane id="6-12_2" index="2" speed="11.18" length="200.00" shape="1.60,710.40 1.60,900.00"/>
    </edge>
    <edge id="6-4" from="6" to="4" priority="2" length="220.00">
        <lane id="6-4_0" index="0" speed="11.18" length="220.00" shape="-8.00,696.00 -8.00,472.48"/>
        <lane id="6-4_1" index="1" speed="11.18" length="220.00" shape="-4.80,696.00 -4.80,472.48"/>
        <lane id="6-4_2" index="2" speed="11.18" length="220.00" shape="-1.60,696.00 -1.60,472.48"/>
    </edge>
    <edge id="71-1" from="71" to="1" priority="1" length="250.45">
        <lane id="71-1_0" index="0" speed="11.18" length="250.45" shape="-249.71,-19.79 -14.28,-5.67"/>
        <lane id="71-1_1" index="1" speed="11.18" length="250.45" shape="-249.90,-16.60 -14.11,-2.45"/>
    </edge>
    <edge id="9-2" from="9" to="2" priority="1" length="215.41">
        <lane id="9-2_0" index="0" speed="11.18" length="215.41" shape="-200.59,328.51 -13.91,253.84"/>
    </edge>

    <tlLogic id="1" type="actuated" programID="0" offset="0">
        <phase duration="35" state="GrrrGGGGGggg" minDur="7" maxDur="50"/>
        <phase duration="4"  state="yrrryyyyyggg"/>
        <phase duration="6"  state="rrrrrrrrrGGG" minDur="7" maxDur="50"/>
        <phase duration="4"  state="rrrrrrrrryyy"/>
        <phase duration="1"  state="rrrrrrrrrrrr"/>
        <phase duration="35" state="GGGGGrrrrrrr" minDur="5" maxDur="50"/>
        <phase duration="4"  state="yyyyyrrrrrrr"/>
        <phase duration="1"  state="rrrrrrrrrrrr"/>
    </tlLogic>
    <tlLogic id="2" type="actuated" programID="0" offset="0">
        <phase duration="27" state="GGGGGGGgrrrrr" minDur="5" maxDur="50"/>
        <phase duration="3"  state="yyyyyyyyrrrrr"/>
        <phase duration="27" state="rrrrrrrrrrGGG" minDur="5" maxDur="50"/>
        <phase duration="3"  state="rrrrrrrrrryyy"/>
        <phase duration="27" state="GrrrrrrrGGrrr" minDur="5" maxDur="50"/>
        <phase duration="3"  state="Grrrrrrryyrrr"/>
    </tlLogic>
    <tlLogic id="3" type="actuated" programID="0" offset="0">
        <phase duration="41" state="GGGrrr" minDur="5" maxDur="50"/>
        <phase duration="4"  state="yyyrrr"/>
        <phase duration="41" state="rrrGGG" minDur="7" maxDur="50"/>
        <phase duration="4"  state="rrryyy"/>
    </tlLogic>
    <tlLogic id="4" type="actuated" programID="0" offset="0">
        <phase duration="82" state="GGGggGGGG" minDur="5" maxDur="50"/>
        <phase duration="3"  state="yyyyyyyyy"/>
        <phase duration="5"  state="rrrrrrrrr"/>
    </tlLogic>
    <tlLogic id="5" type="actuated" programID="0" offset="0">
        <phase duration="82" state="GGGG" minDur="5" maxDur="50"/>
        <phase duration="3"  state="yyyy"/>
        <phase duration="5"  state="rrrr"/>
    </tlLogic>
    <tlLogic id="6" type="actuated" programID="0" offset="0">
        <phase duration="42" state="GGGrrrrGGG" minDur="5" maxDur="50"/>
        <phase duration="3"  state="yyyrrrryyy"/>
        <phase duration="42" state="rrrGGGGrrr" minDur="5" maxDur="50"/>
        <phase duration="3"  state="rrryyyyrrr"/>
    </tlLogic>

    <junction id="1" type="traffic_light" x="0.00" y="0.00" incLanes="2-1_0 2-1_1 2-1_2 3-1_0 3-1_1 3-1_2 71-1_0 71-1_1" intLanes=":1_0_0 :1_1_0 :1_1_1 :1_1_2 :1_4_0 :1_5_0 :1_6_0 :1_6_1 :1_6_2 :1_9_0 :1_12_0 :1_12_1" shape="-9.60,44.67 9.60,44.67 11.39,44.24 19.98,39.95 0.00,-10.99 -9.60,-10.99 -14.36,-7.27 -13.59,7.23">
        <request index="0"  response="000000000000" foes="000000000000" cont="0"/>
        <request index="1"  response="110111100000" foes="111111100000" cont="0"/>
        <request index="2"  response="110111100000" foes="111111100000" cont="0"/>
        <request index="3"  response="110111100000" foes="111111100000" cont="0"/>
        <request index="4"  response="000000000000" foes="000000000000" cont="0"/>
        <request index="5"  response="000000000000" foes="110000001110" cont="0"/>
        <request index="6"  response="000000000000" foes="001000001110" cont="0"/>
        <request index="7"  response="000000000000" foes="001000001110" cont="0"/>
        <request index="8"  response="000000000000" foes="001000001110" cont="0"/>
        <request index="9"  response="000111001110" foes="000111001110" cont="0"/>
        <request index="10" response="000000101110" foes="000000101110" cont="1"/>
        <request index="11" response="000000101110" foes="000000101110" cont="1"/>
    </junction>
    <junction id="10" type="dead_end" x="-220.00" y="180.00" incLanes="2-10_0" intLanes="" shape="-220.00,180.00 -220.97,183.05 -220.00,180.00"/>
    <junction id="11" type="dead_end" x="450.00" y="700.00" incLanes="" intLanes="" shape="450.00,700.00 450.00,706.40"/>
    <junction id="12" type="dead_end" x="0.00" y="900.00" incLanes="6-12_0 6-12_1 6-12_2" intLanes="" shape="0.00,900.00 9.60,900.00 0.00,900.00"/>
    <junction id="2" type="traffic_light" x="0.00" y="250.00" incLanes="4-2_0 4-2_1 4-2_2 1-2_0 1-2_1 1-2_2 10-2_0 9-2_0" intLanes=":2_0_0 :2_1_0 :2_1_1 :2_1_2 :2_4_0 :2_4_1 :2_4_2 :2_13_0 :2_8_0 :2_9_0 :2_10_0 :2_11_0 :2_12_0" shape="-9.60,257.84 9.60,257.84 9.60,239.59 -9.60,239.59 -13.41,242.37 -15.35,248.47 -14.50,252.35 -13.31,255.33">
        <request index="0"  response="0000000000000" foes="1110010000000" cont="0"/>
        <request index="1"  response="0000000000000" foes="1101110000000" cont="0"/>
        <request index="2"  response="0000000000000" foes="1101110000000" cont="0"/>
        <request index="3"  response="0000000000000" foes="1101110000000" cont="0"/>
        <request index="4"  response="0000000000000" foes="1001000000000" cont="0"/>
        <request index="5"  response="0000000000000" foes="1001000000000" cont="0"/>
        <request index="6"  response="0000000000000" foes="1001000000000" cont="0"/>
        <request index="7"  response="0000000001111" foes="0111000001111" cont="1"/>
        <request index="8"  response="0000000001110" foes="0000000001110" cont="0"/>
        <request index="9"  response="0000011111110" foes="0100011111110" cont="0"/>
        <request index="10" response="0000010000001" foes="0000010000001" cont="0"/>
        <request index="11" response="0001010001111" foes="0001010001111" cont="0"/>
        <request index="12" response="0000001111111" foes="0000001111111" cont="0"/>
    </junction>
    <junction id="3" type="traffic_light" x="150.00" y="300.00" incLanes="5-3_0 5-3_1 4-3_0 4-3_1 4-3_2" intLanes=":3_0_0 :3_0_1 :3_0_2 :3_3_0 :3_3_1 :3_3_2" shape="145.56,308.63 151.77,307.08 146.02,292.04 137.44,296.34 135.88,301.95 143.25,308.10">
        <request index="0" response="111000" foes="111000" cont="0"/>
        <request index="1" response="111000" foes="111000" cont="0"/>
        <request index="2" response="111000" foes="111000" cont="0"/>
        <request index="3" response="000000" foes="000111" cont="0"/>
        <request index="4" response="000000" foes="000111" cont="0"/>
        <request index="5" response="000000" foes="000111" cont="0"/>
    </junction>
    <junction id="4" type="traffic_light" x="0.00" y="480.00" incLanes="6-4_0 6-4_1 6-4_2 2-4_0 2-4_1 2-4_2" intLanes=":4_0_0 :4_0_1 :4_0_2 :4_9_0 :4_9_1 :4_5_0 :4_6_0 :4_6_1 :4_6_2" shape="-9.60,472.48 9.60,472.48 19.54,456.56 12.16,450.41 9.60,449.48 -9.60,449.48">
        <request index="0" response="000000000" foes="000000000" cont="0"/>
        <request index="1" response="000000000" foes="000000000" cont="0"/>
        <request index="2" response="000000000" foes="000000000" cont="0"/>
        <request index="3" response="111000000" foes="111000000" cont="1"/>
        <request index="4" response="111000000" foes="111000000" cont="1"/>
        <request index="5" response="000000000" foes="000000000" cont="0"/>
        <request index="6" response="000000000" foes="000011000" cont="0"/>
        <request index="7" response="000000000" foes="000011000" cont="0"/>
        <request index="8" response="000000000" foes="000011000" cont="0"/>
    </junction>
    <junction id="5" type="traffic_light" x="250.00" y="700.00" incLanes="11-5_0 11-5_1" intLanes=":5_0_0 :5_0_1 :5_2_0 :5_2_1" shape="253.12,706.40 253.12,700.00 248.85,695.42 242.65,696.97 240.28,700.00 240.28,706.40">
        <request index="0" response="0000" foes="0000" cont="0"/>
        <request index="1" response="0000" foes="0000" cont="0"/>
        <request index="2" response="0000" foes="0000" cont="0"/>
        <request index="3" response="0000" foes="0000" cont="0"/>
    </junction>
    <junction id="6" type="traffic_light" x="0.00" y="700.00" incLanes="12-6_0 12-6_1 12-6_2 5-6_0 5-6_1 4-6_0 4-6_1 4-6_2" intLanes=":6_0_0 :6_0_1 :6_0_2 :6_3_0 :6_3_1 :6_5_0 :6_5_1 :6_7_0 :6_7_1 :6_7_2" shape="-9.60,710.40 9.60,710.40 13.60,706.40 13.60,700.00 9.60,696.00 -9.60,696.00">
        <request index="0" response="0000000000" foes="0001100000" cont="0"/>
        <request index="1" response="0000000000" foes="0001100000" cont="0"/>
        <request index="2" response="0000000000" foes="0001100000" cont="0"/>
        <request index="3" response="1110000000" foes="1110000000" cont="0"/>
        <request index="4" response="1110000000" foes="1110000000" cont="0"/>
        <request index="5" response="1110000111" foes="1110000111" cont="0"/>
        <request index="6" response="1110000111" foes="1110000111" cont="0"/>
        <request index="7" response="0000000000" foes="0001111000" cont="0"/>
        <request index="8" response="0000000000" foes="0001111000" cont="0"/>
        <request index="9" response="0000000000" foes="0001111000" cont="0"/>
    </junction>
    <junction id="70" type="dead_end" x="-250.00" y="15.00" incLanes="1-70_0 1-70_1" intLanes="" shape="-249.62,21.39 -250.00,15.00"/>
    <junction id="71" type="dead_end" x="-250.00" y="-15.00" incLanes="" intLanes="" shape="-250.00,-15.00 -249.62,-21.39"/>
    <junction id="8" type="dead_end" x="0.00" y="-200.00" incLanes="1-8_0 1-8_1 1-8_2" intLanes="" shape="-9.60,-200.00 0.00,-200.00"/>
    <junction id="9" type="dead_end" x="-200.00" y="330.00" incLanes="" intLanes="" shape="-200.00,330.00 -201.19,327.03"/>

    <junction id=":1_12_0" type="internal" x="1.96" y="17.66" incLanes=":1_10_0 3-1_0" intLanes=":1_1_0 :1_1_1 :1_1_2 :1_5_0"/>
    <junction id=":1_12_1" type="internal" x="-2.16" y="10.63" incLanes=":1_10_1 3-1_0" intLanes=":1_1_0 :1_1_1 :1_1_2 :1_5_0"/>
    <junction id=":2_13_0" type="internal" x="0.88" y="243.20" incLanes=":2_7_0 4-2_0 4-2_1 4-2_2" intLanes=":2_0_0 :2_1_0 :2_1_1 :2_1_2 :2_9_0 :2_10_0 :2_11_0"/>
    <junction id=":4_9_0" type="internal" x="-0.88" y="469.25" incLanes=":4_3_0 2-4_0 2-4_1 2-4_2" intLanes=":4_6_0 :4_6_1 :4_6_2"/>
    <junction id=":4_9_1" type="internal" x="-0.87" y="469.91" incLanes=":4_3_1 2-4_0 2-4_1 2-4_2" intLanes=":4_6_0 :4_6_1 :4_6_2"/>

    <connection from="1-2" to="2-4" fromLane="0" toLane="0" via=":2_4_0" tl="2" linkIndex="4" dir="s" state="O"/>
    <connection from="1-2" to="2-4" fromLane="1" toLane="1" via=":2_4_1" tl="2" linkIndex="5" dir="s" state="O"/>
    <connection from="1-2" to="2-4" fromLane="2" toLane="2" via=":2_4_2" tl="2" linkIndex="6" dir="s" state="O"/>
    <connection from="1-2" to="2-10" fromLane="2" toLane="0" via=":2_7_0" tl="2" linkIndex="7" dir="l" state="o"/>
    <connection from="10-2" to="2-1" fromLane="0" toLane="0" via=":2_8_0" tl="2" linkIndex="8" dir="r" state="o"/>
    <connection from="10-2" to="2-4" fromLane="0" toLane="1" via=":2_9_0" tl="2" linkIndex="9" dir="l" state="o"/>
    <connection from="11-5" to="5-6" fromLane="0" toLane="0" via=":5_0_0" tl="5" linkIndex="0" dir="s" state="O"/>
    <connection from="11-5" to="5-6" fromLane="1" toLane="1" via=":5_0_1" tl="5" linkIndex="1" dir="s" state="O"/>
    <connection from="11-5" to="5-3" fromLane="1" toLane="0" via=":5_2_0" tl="5" linkIndex="2" dir="l" state="O"/>
    <connection from="11-5" to="5-3" fromLane="1" toLane="1" via=":5_2_1" tl="5" linkIndex="3" dir="l" state="O"/>
    <connection from="12-6" to="6-4" fromLane="0" toLane="0" via=":6_0_0" tl="6" linkIndex="0" dir="s" state="O"/>
    <connection from="12-6" to="6-4" fromLane="1" toLane="1" via=":6_0_1" tl="6" linkIndex="1" dir="s" state="O"/>
    <connection from="12-6" to="6-4" fromLane="2" toLane="2" via=":6_0_2" tl="6" linkIndex="2" dir="s" state="O"/>
    <connection from="2-1" to="1-70" fromLane="0" toLane="0" via=":1_0_0" tl="1" linkIndex="0" dir="r" state="O"/>
    <connection from="2-1" to="1-8" fromLane="0" toLane="0" via=":1_1_0" tl="1" linkIndex="1" dir="s" state="o"/>
    <connection from="2-1" to="1-8" fromLane="1" toLane="1" via=":1_1_1" tl="1" linkIndex="2" dir="s" state="o"/>
    <connection from="2-1" to="1-8" fromLane="2" toLane="2" via=":1_1_2" tl="1" linkIndex="3" dir="s" state="o"/>
    <connection from="2-4" to="4-3" fromLane="0" toLane="0" via=":4_5_0" tl="4" linkIndex="5" dir="r" state="O"/>
    <connection from="2-4" to="4-6" fromLane="0" toLane="0" via=":4_6_0" tl="4" linkIndex="6" dir="s" state="O"/>
    <connection from="2-4" to="4-6" fromLane="1" toLane="1" via=":4_6_1" tl="4" linkIndex="7" dir="s" state="O"/>
    <connection from="2-4" to="4-6" fromLane="2" toLane="2" via=":4_6_2" tl="4" linkIndex="8" dir="s" state="O"/>
    <connection from="3-1" to="1-2" fromLane="0" toLane="0" via=":1_4_0" tl="1" linkIndex="4" dir="r" state="O"/>
    <connection from="3-1" to="1-70" fromLane="0" toLane="1" via=":1_5_0" tl="1" linkIndex="5" dir="R" state="O"/>
    <connection from="3-1" to="1-8" fromLane="0" toLane="0" via=":1_6_0" tl="1" linkIndex="6" dir="s" state="O"/>
    <connection from="3-1" to="1-8" fromLane="1" toLane="1" via=":1_6_1" tl="1" linkIndex="7" dir="s" state="O"/>
    <connection from="3-1" to="1-8" fromLane="2" toLane="2" via=":1_6_2" tl="1" linkIndex="8" dir="s" state="O"/>
    <connection from="4-2" to="2-10" fromLane="0" toLane="0" via=":2_0_0" tl="2" linkIndex="0" dir="r" state="O"/>
    <connection from="4-2" to="2-1" fromLane="0" toLane="0" via=":2_1_0" tl="2" linkIndex="1" dir="s" state="O"/>
    <connection from="4-2" to="2-1" fromLane="1" toLane="1" via=":2_1_1" tl="2" linkIndex="2" dir="s" state="O"/>
    <connection from="4-2" to="2-1" fromLane="2" toLane="2" via=":2_1_2" tl="2" linkIndex="3" dir="s" state="O"/>
    <connection from="4-3" to="3-1" fromLane="0" toLane="0" via=":3_3_0" tl="3" linkIndex="3" dir="r" state="O"/>
    <connection from="4-3" to="3-1" fromLane="1" toLane="1" via=":3_3_1" tl="3" linkIndex="4" dir="r" state="O"/>
    <connection from="4-3" to="3-1" fromLane="2" toLane="2" via=":3_3_2" tl="3" linkIndex="5" dir="r" state="O"/>
    <connection from="4-6" to="6-12" fromLane="0" toLane="0" via=":6_7_0" tl="6" linkIndex="7" dir="s" state="O"/>
    <connection from="4-6" to="6-12" fromLane="1" toLane="1" via=":6_7_1" tl="6" linkIndex="8" dir="s" state="O"/>
    <connection from="4-6" to="6-12" fromLane="2" toLane="2" via=":6_7_2" tl="6" linkIndex="9" dir="s" state="O"/>
    <connection from="5-3" to="3-1" fromLane="0" toLane="0" via=":3_0_0" tl="3" linkIndex="0" dir="s" state="o"/>
    <connection from="5-3" to="3-1" fromLane="1" toLane="1" via=":3_0_1" tl="3" linkIndex="1" dir="s" state="o"/>
    <connection from="5-3" to="3-1" fromLane="1" toLane="2" via=":3_0_2" tl="3" linkIndex="2" dir="s" state="o"/>
    <connection from="5-6" to="6-12" fromLane="0" toLane="0" via=":6_3_0" tl="6" linkIndex="3" dir="r" state="o"/>
    <connection from="5-6" to="6-12" fromLane="1" toLane="1" via=":6_3_1" tl="6" linkIndex="4" dir="r" state="o"/>
    <connection from="5-6" to="6-4" fromLane="1" toLane="1" via=":6_5_0" tl="6" linkIndex="5" dir="l" state="o"/>
    <connection from="5-6" to="6-4" fromLane="1" toLane="2" via=":6_5_1" tl="6" linkIndex="6" dir="l" state="o"/>
    <connection from="6-4" to="4-2" fromLane="0" toLane="0" via=":4_0_0" tl="4" linkIndex="0" dir="s" state="O"/>
    <connection from="6-4" to="4-2" fromLane="1" toLane="1" via=":4_0_1" tl="4" linkIndex="1" dir="s" state="O"/>
    <connection from="6-4" to="4-2" fromLane="2" toLane="2" via=":4_0_2" tl="4" linkIndex="2" dir="s" state="O"/>
    <connection from="6-4" to="4-3" fromLane="2" toLane="1" via=":4_3_0" tl="4" linkIndex="3" dir="L" state="o"/>
    <connection from="6-4" to="4-3" fromLane="2" toLane="2" via=":4_3_1" tl="4" linkIndex="4" dir="L" state="o"/>
    <connection from="71-1" to="1-8" fromLane="0" toLane="0" via=":1_9_0" tl="1" linkIndex="9" dir="r" state="o"/>
    <connection from="71-1" to="1-2" fromLane="1" toLane="1" via=":1_10_0" tl="1" linkIndex="10" dir="l" state="o"/>
    <connection from="71-1" to="1-2" fromLane="1" toLane="2" via=":1_10_1" tl="1" linkIndex="11" dir="l" state="o"/>
    <connection from="9-2" to="2-10" fromLane="0" toLane="0" via=":2_10_0" tl="2" linkIndex="10" dir="r" state="o"/>
    <connection from="9-2" to="2-1" fromLane="0" toLane="1" via=":2_11_0" tl="2" linkIndex="11" dir="R" state="o"/>
    <connection from="9-2" to="2-4" fromLane="0" toLane="2" via=":2_12_0" tl="2" linkIndex="12" dir="l" state="o"/>

    <connection from=":1_0" to="1-70" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":1_1" to="1-8" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":1_1" to="1-8" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":1_1" to="1-8" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":1_4" to="1-2" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":1_5" to="1-70" fromLane="0" toLane="1" dir="R" state="M"/>
    <connection from=":1_6" to="1-8" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":1_6" to="1-8" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":1_6" to="1-8" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":1_9" to="1-8" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":1_10" to="1-2" fromLane="0" toLane="1" via=":1_12_0" dir="l" state="m"/>
    <connection from=":1_12" to="1-2" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":1_10" to="1-2" fromLane="1" toLane="2" via=":1_12_1" dir="l" state="m"/>
    <connection from=":1_12" to="1-2" fromLane="1" toLane="2" dir="l" state="M"/>
    <connection from=":2_0" to="2-10" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":2_1" to="2-1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":2_1" to="2-1" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":2_1" to="2-1" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":2_4" to="2-4" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":2_4" to="2-4" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":2_4" to="2-4" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":2_7" to="2-10" fromLane="0" toLane="0" via=":2_13_0" dir="l" state="m"/>
    <connection from=":2_13" to="2-10" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":2_8" to="2-1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":2_9" to="2-4" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":2_10" to="2-10" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":2_11" to="2-1" fromLane="0" toLane="1" dir="R" state="M"/>
    <connection from=":2_12" to="2-4" fromLane="0" toLane="2" dir="l" state="M"/>
    <connection from=":3_0" to="3-1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":3_0" to="3-1" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":3_0" to="3-1" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":3_3" to="3-1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":3_3" to="3-1" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":3_3" to="3-1" fromLane="2" toLane="2" dir="r" state="M"/>
    <connection from=":4_0" to="4-2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":4_0" to="4-2" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":4_0" to="4-2" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":4_3" to="4-3" fromLane="0" toLane="1" via=":4_9_0" dir="L" state="m"/>
    <connection from=":4_9" to="4-3" fromLane="0" toLane="1" dir="L" state="M"/>
    <connection from=":4_3" to="4-3" fromLane="1" toLane="2" via=":4_9_1" dir="L" state="m"/>
    <connection from=":4_9" to="4-3" fromLane="1" toLane="2" dir="L" state="M"/>
    <connection from=":4_5" to="4-3" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":4_6" to="4-6" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":4_6" to="4-6" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":4_6" to="4-6" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":5_0" to="5-6" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":5_0" to="5-6" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":5_2" to="5-3" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":5_2" to="5-3" fromLane="1" toLane="1" dir="l" state="M"/>
    <connection from=":6_0" to="6-4" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":6_0" to="6-4" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":6_0" to="6-4" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":6_3" to="6-12" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":6_3" to="6-12" fromLane="1" toLane="1" dir="r" state="M"/>
    <connection from=":6_5" to="6-4" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":6_5" to="6-4" fromLane="1" toLane="2" dir="l" state="M"/>
    <connection from=":6_7" to="6-12" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":6_7" to="6-12" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":6_7" to="6-12" fromLane="2" toLane="2" dir="s" state="M"/>

</net>
