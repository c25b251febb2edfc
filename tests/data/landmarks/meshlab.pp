<!DOCTYPE PickedPoints>
<PickedPoints>
 <DocumentData>
  <DateTime time="14:03:12" date="2026-11-30"/>
  <User name="forensics"/>
  <DataFileName name="face.ply"/>
  <templateName name="face23"/>
 </DocumentData>
 <point x="1.5" y="-95.25" z="30.125" active="1" name="nasion"/>
 <point x="0" y="-110.5" z="0.75" active="1" name="pronasale"/>
 <point x="-0.25" y="-98" z="-55.5" active="1" name="pogonion"/>
</PickedPoints>
