<?xml version="1.0" encoding="utf-8"?>
<!DOCTYPE cables [
  <!ATTLIST cable_set id ID #REQUIRED>
]>

<cables>
  <cable_set id="only">
    <cable_ideal name="cable 1" attachment_reference="com">
      <properties>
        <force_min>0.0</force_min>
        <force_max>40</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-0.5 -0.75 0.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.05 0.0 0.0</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 2" attachment_reference="com">
      <properties>
        <force_min>0.0</force_min>
        <force_max>40</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>1.5 -0.75 0.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.05 0.0 0.0</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 3" attachment_reference="com">
      <properties>
        <force_min>0.0</force_min>
        <force_max>40</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>1.5 1.25 0.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.05 0.0 0.0</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 4" attachment_reference="com">
      <properties>
        <force_min>0.0</force_min>
        <force_max>40</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-0.5 1.25 0.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.05 0.0 0.0</location>
        </attachment>
      </attachments>
    </cable_ideal>
  </cable_set>
</cables>
