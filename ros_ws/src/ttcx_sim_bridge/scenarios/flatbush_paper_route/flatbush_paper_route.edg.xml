<edges>
    <edge id="1-2" from="1" to="2" numLanes="3" speed="11.176" length="250.00" priority="2"/>
    <edge id="1-70" from="1" to="70" numLanes="2" speed="11.176" length="250.45" priority="1"/>
    <edge id="1-8" from="1" to="8" numLanes="3" speed="11.176" length="200.00" priority="2"/>
    <edge id="2-1" from="2" to="1" numLanes="3" speed="11.176" length="250.00" priority="2"/>
    <edge id="2-4" from="2" to="4" numLanes="3" speed="11.176" length="230.00" priority="2"/>
    <edge id="2-10" from="2" to="10" numLanes="1" speed="11.176" length="230.87" priority="1"/>
    <edge id="3-1" from="3" to="1" numLanes="3" speed="17.880" length="335.41" priority="2"/>
    <edge id="4-2" from="4" to="2" numLanes="3" speed="11.176" length="230.00" priority="2"/>
    <edge id="4-3" from="4" to="3" numLanes="3" speed="17.880" length="234.31" priority="2"/>
    <edge id="4-6" from="4" to="6" numLanes="3" speed="11.176" length="220.00" priority="2"/>
    <edge id="5-3" from="5" to="3" numLanes="2" speed="11.176" length="412.31" priority="1"/>
    <edge id="5-6" from="5" to="6" numLanes="2" speed="11.176" length="250.00" priority="1"/>
    <edge id="6-4" from="6" to="4" numLanes="3" speed="11.176" length="220.00" priority="2"/>
    <edge id="6-12" from="6" to="12" numLanes="3" speed="11.176" length="200.00" priority="2"/>
    <edge id="71-1" from="71" to="1" numLanes="2" speed="11.176" length="250.45" priority="1"/>
    <edge id="9-2" from="9" to="2" numLanes="1" speed="11.176" length="215.41" priority="1"/>
    <edge id="10-2" from="10" to="2" numLanes="1" speed="11.176" length="230.87" priority="1"/>
    <edge id="11-5" from="11" to="5" numLanes="2" speed="11.176" length="200.00" priority="1"/>
    <edge id="12-6" from="12" to="6" numLanes="3" speed="11.176" length="200.00" priority="2"/>
</edges>
