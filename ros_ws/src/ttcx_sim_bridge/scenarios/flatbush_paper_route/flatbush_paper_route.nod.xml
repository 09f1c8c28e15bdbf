<nodes>
    <node id="1" x="0.00" y="0.00" type="traffic_light"/>
    <node id="2" x="0.00" y="250.00" type="traffic_light"/>
    <node id="3" x="150.00" y="300.00" type="traffic_light"/>
    <node id="4" x="0.00" y="480.00" type="traffic_light"/>
    <node id="5" x="250.00" y="700.00" type="traffic_light"/>
    <node id="6" x="0.00" y="700.00" type="traffic_light"/>
    <node id="8" x="0.00" y="-200.00" type="priority"/>
    <node id="9" x="-200.00" y="330.00" type="priority"/>
    <node id="10" x="-220.00" y="180.00" type="priority"/>
    <node id="11" x="450.00" y="700.00" type="priority"/>
    <node id="12" x="0.00" y="900.00" type="priority"/>
    <node id="70" x="-250.00" y="15.00" type="priority"/>
    <node id="71" x="-250.00" y="-15.00" type="priority"/>
</nodes>
